"""Automated data collection (L3): the paper's release-until-slip trial protocol on injected devices."""
