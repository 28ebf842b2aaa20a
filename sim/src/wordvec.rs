//! (module under construction: wordvec)
