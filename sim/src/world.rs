//! (module under construction: world)
