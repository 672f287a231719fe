"""gcs_tui."""
