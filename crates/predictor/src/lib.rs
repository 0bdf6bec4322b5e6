//! tactile-predictor (under construction)
