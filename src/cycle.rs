//! Drive cycles (stub; being written).
