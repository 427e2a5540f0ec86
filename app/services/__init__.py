"""What the entry points (api/, cli/, teleop/, worker/) share, between them and db/: with db/,
the only code that touches SQL."""
