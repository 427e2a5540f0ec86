"""The background worker: claims jobs from the database and runs them (train, evaluate)."""
