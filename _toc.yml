format: jb-book
root: book/intro
parts:
  - caption: The paper, rerun
    chapters:
      - file: notebooks/01_simulation_environment
  - caption: About this book
    chapters:
      - file: book/reproducibility
