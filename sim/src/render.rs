//! (module under construction: render)
