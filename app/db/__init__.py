"""The episode store. Entry points, each in its own module so importing one stays cheap:
`migrate.open_store()` (upgrade, then a session factory), `recorder.EpisodeRecorder`,
`datasets.create_dataset`, `loading.load_dataset` / `load_episodes`, `stored_episodes` (what
export reads), `queries` for reads."""
