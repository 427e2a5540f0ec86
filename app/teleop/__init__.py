"""The browser cockpit: teleoperating the simulated robot with protocol guidance (viser)."""
