"""The shipped configuration files, installed as the package ``exms_gym.configs``.

Read them through :func:`exms_gym.config.config_path`; this file only makes the folder a
package so that the wheel and an editable install both find it.
"""
