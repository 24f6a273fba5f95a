format: jb-book
root: book/intro
chapters:
  - file: book/problem
  - file: book/01_model
  - file: book/02_necessary_conditions
  - file: book/03_collocation
  - file: book/04_switching_structure
  - file: book/05_shooting
  - file: book/06_objectives
  - file: book/07_design_study
  - file: book/appendix_benchmark
  - file: book/bibliography
