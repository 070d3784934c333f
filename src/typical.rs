//! Typical baseline (stub; being written).
