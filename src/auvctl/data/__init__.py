"""Data files shipped with auvctl (see each folder's PROVENANCE.md)."""
