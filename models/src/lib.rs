//! Robot and scene data (URDF) read into typed kinematic trees: not built yet (see the arm FMU issue).
