"""Studies built on the methods: Table 3 and its cross integrals, the time-energy trade-off, the J3 analysis."""
