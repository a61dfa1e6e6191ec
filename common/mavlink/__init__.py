"""MAVLink as both sides speak it: the dialect, PX4's conventions, links, tlogs and the
parameter value codec."""
