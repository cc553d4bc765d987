//! The arm FMU: not built yet (see the project's issues). The crate exists so that the workspace has its final layout.
