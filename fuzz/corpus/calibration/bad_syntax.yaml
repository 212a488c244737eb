not: [a, calibration
