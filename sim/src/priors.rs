//! (module under construction: priors)
