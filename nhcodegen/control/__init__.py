"""Control design: adaptive backstepping (Theorem III.1) and the closed loop."""
