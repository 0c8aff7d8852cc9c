"""Force sources and other sensors (forcelfd plugins of kind ``sensor``).

Importing this package registers the built-in sensors.
"""
