"""Reading and writing files: one archive format, tables, atomic writes."""
