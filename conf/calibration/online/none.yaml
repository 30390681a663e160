# Online calibration off: the tube and the chance-constraint level are what the setup gives.
mode: none
