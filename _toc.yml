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
      - file: notebooks/06_accuracy_paradox
      - file: notebooks/07_benchmarks
      - file: notebooks/08_appendix
      - file: notebooks/09_performance
  - caption: Beyond the paper
    chapters:
      - file: notebooks/10_beyond_the_paper
      - file: notebooks/11_reference_simulator
      - file: notebooks/12_inhabited_house
  - caption: About this book
    chapters:
      - file: book/methods
      - file: notebooks/99_reproducibility
