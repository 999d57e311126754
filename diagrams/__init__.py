"""Factories that build whole diagrams from typed scenarios."""
