"""The stand's instruments, one module each. Imports neither ``bench`` nor ``analysis``."""
