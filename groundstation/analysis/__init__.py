"""The paper's method on flight logs: metrics and plots (`report`), system identification
(`identify`, Tables I and II), controller tuning (`tune`, the Z-N step)."""
