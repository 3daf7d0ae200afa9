"""What every FMU adapter shares: the variable table, the slave base class (bundled), the build."""
