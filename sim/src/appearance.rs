//! (module under construction: appearance)
