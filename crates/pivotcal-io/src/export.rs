//! Calibration output formats (being written).
