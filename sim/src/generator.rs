//! (module under construction: generator)
