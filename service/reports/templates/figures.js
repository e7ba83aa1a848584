// Draw each figure of the page from the Plotly JSON the server wrote in its data-figure.
for (const element of document.querySelectorAll("[data-figure]")) {
  const figure = JSON.parse(element.dataset.figure);
  Plotly.newPlot(element, figure.data, figure.layout, {responsive: true, displaylogo: false});
}
