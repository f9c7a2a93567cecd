"""Dataset adapters and runs that turn published datasets into ``seq.npz`` sequences."""
