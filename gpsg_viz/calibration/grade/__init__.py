"""The road's grade, by its source: GPS altitude against distance (altitude.py), the
barometer's height against the filter's own distance (barometer.py), the gyroscope's pitch
rate carried through outages (gyro.py). Which one a replay takes is GradeCalibration's
`source` (calibrate.py, `--grade`)."""
