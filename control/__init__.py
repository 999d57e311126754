"""The controllers' pure cores: configurations, statistics, the OCP and its
solvers. Imports only ``model``; nothing here knows about Drake systems."""
