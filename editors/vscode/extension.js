// Starts `rover lsp` for .mis files (vscode-languageclient over stdio).
const vscode = require('vscode');
const { LanguageClient } = require('vscode-languageclient/node');

let client;

function activate(context) {
  const command = vscode.workspace.getConfiguration('rover').get('path', 'rover');
  client = new LanguageClient(
    'rover',
    'Rover missions',
    { command, args: ['lsp'] },
    { documentSelector: [{ scheme: 'file', language: 'rover' }] }
  );
  context.subscriptions.push(client);
  return client.start();
}

function deactivate() {
  return client ? client.stop() : undefined;
}

module.exports = { activate, deactivate };
