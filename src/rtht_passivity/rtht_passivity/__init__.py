"""Energy observer and passivity controller (paper section 2.1)."""
