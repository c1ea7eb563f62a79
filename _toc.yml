# Table of contents (Jupyter Book 1.x, sphinx-external-toc format).
format: jb-book
root: book/intro
parts:
  - caption: The paper, reproduced
    numbered: true
    chapters:
      - file: notebooks/01-wave-spectrum
      - file: notebooks/02-ship-motion
      - file: notebooks/03-imu-sensor-model
      - file: notebooks/04-jacobians
      - file: notebooks/05-ekf
      - file: notebooks/06-comparison
  - caption: Beyond the paper
    numbered: true
    chapters:
      - file: notebooks/07-sea-states
      - file: notebooks/08-real-data
      - file: notebooks/09-real-motion
      - file: notebooks/10-heave
      - file: notebooks/11-mekf-design
      - file: notebooks/12-manoeuvres
  - caption: Results
    chapters:
      - file: book/claims
      - file: book/errata
  - caption: Using the book
    chapters:
      - file: book/conventions
      - file: book/api
      - file: book/rerun
      - file: book/status
      - file: book/references
