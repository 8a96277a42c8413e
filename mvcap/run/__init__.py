"""``mvcap run``: its settings (config), and the driver that joins the stages."""
