"""Sampled-data control: the generated controller run at a fixed rate on a plant it does not integrate,
from measurements (encoders, noise), with a delay, saturating inputs and robust update laws."""
