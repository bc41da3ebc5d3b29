"""Readers of the untrusted file formats a problem file points to (URDF), with the standard library
and numpy only, so that both the schema and the model layer can use them."""
