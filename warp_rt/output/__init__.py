"""Writers that know only their inputs: OpenEXR, PNG previews, and the atomic write they share."""
