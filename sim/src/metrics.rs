//! (module under construction: metrics)
