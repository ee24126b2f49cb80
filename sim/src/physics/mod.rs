//! A generalized-coordinate engine for planar kinematic trees, following MuJoCo's formulation.
