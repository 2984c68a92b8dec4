"""Generated robots (make derive). Do not edit."""
