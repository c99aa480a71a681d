"""The pages of the collection (issue 21): server-rendered HTML over the same services as the
API, with the viewer and editors vendored (`vendor.json`), so nothing loads from elsewhere."""
