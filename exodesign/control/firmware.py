"""placeholder"""
__all__ = ["FirmwareTables", "firmware_tables", "write_tables"]
FirmwareTables = firmware_tables = write_tables = None
