title: "r3book: optimal control of the Manutec r3"
author: the r3book authors
copyright: "2026"
only_build_toc_files: true
bibtex_bibfiles: [book/references.bib]
exclude_patterns: ["**.ipynb", ".venv", "_build", "README.md", "reference", "tests", "benchmarks", "_mathjax", ".mathjax", "**/.ipynb_checkpoints"]
execute:
  execute_notebooks: force
  timeout: 1200
  allow_errors: false
  stderr_output: show
parse:
  myst_enable_extensions: [dollarmath, amsmath, colon_fence, deflist]
sphinx:
  config:
    mathjax_path: ../mathjax/tex-chtml.js  # a local copy (make book fetches it), so the book reads offline
    html_extra_path: [_mathjax]
    nb_render_markdown_format: myst
    html_show_copyright: false
    numfig_format: {figure: "Book figure %s"}  # the captions name the paper's figure they redo
    suppress_warnings: ["mystnb.unknown_mime_type"]
html:
  use_repository_button: false
launch_buttons:
  notebook_interface: classic
  binderhub_url: ""
