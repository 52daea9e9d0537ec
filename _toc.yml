format: jb-book
root: book/intro
parts:
  - caption: The paper, rerun
    chapters:
      - file: notebooks/01_simulation_environment
      - file: notebooks/02_excitation_and_source_data
      - file: notebooks/03_pretraining
      - file: notebooks/04_mpc
      - file: notebooks/05_zero_shot_mpc
  - caption: About this book
    chapters:
      - file: book/reproducibility
