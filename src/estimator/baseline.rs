//! Pacejka-fit baseline (seed Eq. 9) fitted by Levenberg–Marquardt.
