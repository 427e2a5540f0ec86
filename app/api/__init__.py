"""The REST API (FastAPI) and the pages it serves."""
