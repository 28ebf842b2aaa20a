//! (module under construction: env)
