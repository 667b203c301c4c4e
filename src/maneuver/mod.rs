//! Maneuvers: courses (ISO 3888-1, ISO 3888-2, single lane change), the FMVSS
//! 126 sine-with-dwell program with its slowly-increasing-steer step, the
//! driver, and the verdicts (cones hit, FMVSS 126 criteria).
