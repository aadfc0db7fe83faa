"""What the site build checks in each tutorial's figures (imported by ``conf.py``).

Kept in a module of its own: sphinx-gallery names a scraper by its qualified name, so
the configuration stays picklable and Sphinx can cache it.
"""

from sphinx_gallery.scrapers import matplotlib_scraper


def scrape_checked(block, block_vars, gallery_conf, **kwargs):
    """sphinx-gallery's matplotlib scraper, refusing a figure with an empty panel.

    A tutorial whose axes draw no finite point (a fit range that selects nothing, a log
    axis of zeros) would otherwise build without a warning and show empty axes.
    """
    import matplotlib.pyplot as plt

    from openmm_granular.analysis.plotting import empty_axes

    for number in plt.get_fignums():
        empty = empty_axes(plt.figure(number))
        if empty:
            names = ", ".join(repr(ax.get_title() or ax.get_ylabel()) for ax in empty)
            raise RuntimeError(f"{block_vars['src_file']}: figure {number} has axes with no "
                               f"finite data point ({names})")
    return matplotlib_scraper(block, block_vars, gallery_conf, **kwargs)
