//! tactile-gp (under construction)
