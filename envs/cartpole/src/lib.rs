//! Cart-Pole (being written).
