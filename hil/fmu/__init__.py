"""The plant as an FMI 2.0 co-simulation FMU: the slave (``slave.py``), its variables and the export."""
