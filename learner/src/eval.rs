//! The evaluation protocol (module under construction).
