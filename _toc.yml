format: jb-book
root: book/intro
chapters:
  - file: book/01_model
