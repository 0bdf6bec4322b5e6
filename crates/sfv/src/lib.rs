//! tactile-sfv (under construction)
